# Erasing the object (NeRaser 3.7), stage two, and removal metrics against the truth.


rule remove_shadows:
    # the removed objects' cast shadows on the support plane, found from every photo and lifted
    # (nerase.inpaint.shadow): every erase variant reads the relit photos
    input:
        unpack(shadow_inputs),
    output:
        shadows=directory(f"{RESULTS}/{{scene}}/shadows"),
    log:
        f"{RESULTS}/logs/remove_shadows/{{scene}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/remove_shadows/{{scene}}.tsv"
    conda:
        "../envs/nerase.yaml"
    threads: 2
    resources:
        mem_mb=4000,
        runtime=20,
    params:
        shadows=config["removal"]["shadows"],
        depth=depth_source,
    script:
        "../scripts/remove_shadows.py"


rule erase_frames:
    # every training frame with the object erased: the method (erased/method) and the removal table's
    # baselines (per_frame: a, skip: b, unrectified: c, pca_box: d, rest_per_frame: e), see nerase.steps.variants
    input:
        unpack(erase_inputs),
    output:
        scene=directory(f"{RESULTS}/{{scene}}/erased/{{variant}}"),
    log:
        f"{RESULTS}/logs/erase_frames/{{scene}}.{{variant}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/erase_frames/{{scene}}.{{variant}}.tsv"
    wildcard_constraints:
        variant="|".join(ERASE_VARIANTS),
    conda:
        "../envs/nerase.yaml"
    threads: 2
    resources:
        mem_mb=4000,
        runtime=30,
    params:
        # only what the variant reads: changing an option reruns only the variants that use it
        inpaint=erase_options,
        depth=depth_source,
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
        field=stage2_field_options,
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
        csv=report(
            f"{RESULTS}/{{scene}}/removal/metrics.csv",
            caption="../report/removal.rst",
            category="{scene}",
            subcategory="removal",
        ),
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
        labels=lambda wc: [m[0] for m in scored_method_folders(wc)],
        folders=lambda wc: [m[1] for m in scored_method_folders(wc)],
        outputs=lambda wc: [m[2] for m in scored_method_folders(wc)],
        truth=removal_truth,
        inputs=lambda wc: scene(wc).input_quality(),
    script:
        "../scripts/removal_metrics.py"


rule render_path:
    # a smooth novel camera path: with the object (stage one) and without it (stage two)
    input:
        scene=f"{RESULTS}/{{scene}}/scene",
        checkpoint=lambda wc: path_checkpoint(wc),
    output:
        path=report(
            directory(f"{RESULTS}/{{scene}}/path/{{which}}"),
            patterns=["{name,[^/]+}.html"],
            caption="../report/path.rst",
            category="{scene}",
            subcategory="novel path",
            labels={"path": "{which}", "video": "{name}"},
        ),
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
