# Erasing the object (NeRaser 3.7), stage two, and removal metrics against the truth.


rule skip_render:
    # the stage-one field rendered with the object box skipped, inside the masks
    input:
        scene=f"{RESULTS}/{{scene}}/scene",
        masks=f"{RESULTS}/{{scene}}/masks",
        geometry=f"{RESULTS}/{{scene}}/geometry",
        checkpoint=f"{RESULTS}/{{scene}}/stage1/field.pt",
    output:
        scene=directory(f"{RESULTS}/{{scene}}/erased/skip"),
    log:
        f"{RESULTS}/logs/skip_render/{{scene}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/skip_render/{{scene}}.tsv"
    conda:
        "../envs/nerase.yaml"
    threads: 2
    resources:
        mem_mb=4000,
        runtime=30,
    params:
        inpaint=config["removal"]["inpaint"],
        truth=lambda wc: truth_kind(scene(wc)),
        kind="skip",
    script:
        "../scripts/erase_frames.py"


rule erase_nsa:
    # the NSA inpainted once and carried to every frame (the full method)
    input:
        scene=f"{RESULTS}/{{scene}}/scene",
        masks=f"{RESULTS}/{{scene}}/masks",
        geometry=f"{RESULTS}/{{scene}}/geometry",
        checkpoint=f"{RESULTS}/{{scene}}/stage1/field.pt",
        skipped=f"{RESULTS}/{{scene}}/erased/skip",
    output:
        scene=directory(f"{RESULTS}/{{scene}}/erased/nsa"),
    log:
        f"{RESULTS}/logs/erase_nsa/{{scene}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/erase_nsa/{{scene}}.tsv"
    conda:
        "../envs/nerase.yaml"
    threads: 2
    resources:
        mem_mb=4000,
        runtime=30,
    params:
        inpaint=config["removal"]["inpaint"],
        truth=lambda wc: truth_kind(scene(wc)),
        kind="nsa",
    script:
        "../scripts/erase_frames.py"


rule erase_unrectified:
    # baseline (c): the full method with the box not rectified to the plane
    input:
        scene=f"{RESULTS}/{{scene}}/scene",
        masks=f"{RESULTS}/{{scene}}/masks",
        geometry=f"{RESULTS}/{{scene}}/geometry",
        checkpoint=f"{RESULTS}/{{scene}}/stage1/field.pt",
    output:
        scene=directory(f"{RESULTS}/{{scene}}/erased/unrectified"),
    log:
        f"{RESULTS}/logs/erase_unrectified/{{scene}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/erase_unrectified/{{scene}}.tsv"
    conda:
        "../envs/nerase.yaml"
    threads: 2
    resources:
        mem_mb=4000,
        runtime=30,
    params:
        inpaint=config["removal"]["inpaint"],
        truth=lambda wc: truth_kind(scene(wc)),
        kind="unrectified",
    script:
        "../scripts/erase_frames.py"


rule inpaint_per_frame:
    # baseline (a): 2D inpainting of each frame's whole mask
    input:
        scene=f"{RESULTS}/{{scene}}/scene",
        masks=f"{RESULTS}/{{scene}}/masks",
    output:
        scene=directory(f"{RESULTS}/{{scene}}/erased/per_frame"),
    log:
        f"{RESULTS}/logs/inpaint_per_frame/{{scene}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/inpaint_per_frame/{{scene}}.tsv"
    conda:
        "../envs/nerase.yaml"
    threads: 2
    resources:
        mem_mb=4000,
        runtime=30,
    params:
        inpaint=config["removal"]["inpaint"],
        truth=lambda wc: truth_kind(scene(wc)),
        kind="per_frame",
    script:
        "../scripts/erase_frames.py"


rule train_stage2:
    input:
        scene=f"{RESULTS}/{{scene}}/erased/{{variant}}",
        geometry=f"{RESULTS}/{{scene}}/geometry",
    output:
        checkpoint=f"{RESULTS}/{{scene}}/stage2/{{variant}}/field.pt",
        curve=f"{RESULTS}/{{scene}}/stage2/{{variant}}/curve.csv",
        report=f"{RESULTS}/{{scene}}/stage2/{{variant}}/train_report.json",
    log:
        f"{RESULTS}/logs/train_stage2/{{scene}}.{{variant}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/train_stage2/{{scene}}.{{variant}}.tsv"
    conda:
        "../envs/nerase.yaml"
    threads: 2
    resources:
        mem_mb=8000,
        runtime=60,
    params:
        field=lambda wc: merge(field_options(wc), config["removal"]["stage2"]),
        seed=config["seed"],
        device=config["device"],
    script:
        "../scripts/train_field.py"


rule render_stage2:
    input:
        scene=f"{RESULTS}/{{scene}}/erased/{{variant}}",
        checkpoint=f"{RESULTS}/{{scene}}/stage2/{{variant}}/field.pt",
    output:
        renders=directory(f"{RESULTS}/{{scene}}/stage2/{{variant}}/renders"),
        metrics=f"{RESULTS}/{{scene}}/stage2/{{variant}}/render_metrics.json",
    log:
        f"{RESULTS}/logs/render_stage2/{{scene}}.{{variant}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/render_stage2/{{scene}}.{{variant}}.tsv"
    conda:
        "../envs/nerase.yaml"
    threads: 2
    resources:
        mem_mb=4000,
        runtime=30,
    script:
        "../scripts/render_field.py"


rule removal_metrics:
    input:
        unpack(removal_metric_inputs),
    output:
        csv=f"{RESULTS}/{{scene}}/removal/metrics.csv",
        summary=f"{RESULTS}/{{scene}}/removal/metrics.json",
    log:
        f"{RESULTS}/logs/removal_metrics/{{scene}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/removal_metrics/{{scene}}.tsv"
    conda:
        "../envs/nerase.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    params:
        labels=lambda wc: [m[0] for m in removal_methods(wc)],
        folders=lambda wc: [m[1] for m in removal_methods(wc)],
        truth=lambda wc: removal_truth(wc),
        held_out=lambda wc: truth_kind(scene(wc)) == "held_out",
    script:
        "../scripts/removal_metrics.py"


rule render_path:
    # a smooth novel camera path: with the object (stage one) and without it (stage two)
    input:
        scene=f"{RESULTS}/{{scene}}/scene",
        checkpoint=lambda wc: path_checkpoint(wc),
    output:
        path=directory(f"{RESULTS}/{{scene}}/path/{{which}}"),
        report=f"{RESULTS}/{{scene}}/path/{{which}}.json",
    log:
        f"{RESULTS}/logs/render_path/{{scene}}.{{which}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/render_path/{{scene}}.{{which}}.tsv"
    wildcard_constraints:
        which="with_object|without_object",
    conda:
        "../envs/nerase.yaml"
    threads: 2
    resources:
        mem_mb=4000,
        runtime=30,
    params:
        frames=config["removal"]["path"]["frames"],
        smooth=config["removal"]["path"]["smooth"],
        fps=config["removal"]["path"]["fps"],
    script:
        "../scripts/render_path.py"
