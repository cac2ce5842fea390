# Object masks in every frame, from one prompt (click, box, mask) or the scene's own masks.


rule object_masks:
    input:
        unpack(depth_inputs),
        scene=f"{RESULTS}/{{scene}}/scene",
    output:
        masks=directory(f"{RESULTS}/{{scene}}/masks"),
        sheet=report(
            f"{RESULTS}/{{scene}}/mask_sheet.png",
            caption="../report/masks.rst",
            category="{scene}",
            subcategory="masks",
        ),
        report=f"{RESULTS}/{{scene}}/masks_report.json",
    log:
        f"{RESULTS}/logs/object_masks/{{scene}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/object_masks/{{scene}}.tsv"
    # before the stage-one field: a bad prompt (a click outside the image) fails in seconds
    priority: 50
    conda:
        "../envs/nerase.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=20,
    params:
        prompt=lambda wc: scene(wc).prompt,
        masks=lambda wc: scene(wc).mask_options,
        base_dir=workflow.basedir,
        depth=depth_source,
    script:
        "../scripts/object_masks.py"
