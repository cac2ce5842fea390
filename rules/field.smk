# Stage-one radiance field: training with held-out evaluation, and renders of the input views.


rule train_stage1:
    input:
        unpack(depth_inputs),
        scene=f"{RESULTS}/{{scene}}/scene",
    output:
        checkpoint=f"{RESULTS}/{{scene}}/stage1/field.pt",
        curve=f"{RESULTS}/{{scene}}/stage1/curve.csv",
        report=f"{RESULTS}/{{scene}}/stage1/train_report.json",
    log:
        f"{RESULTS}/logs/train_stage1/{{scene}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/train_stage1/{{scene}}.tsv"
    conda:
        "../envs/nerase.yaml"
    threads: 2
    resources:
        mem_mb=8000,
        runtime=60,
    params:
        field=field_options,
        seed=config["seed"],
        device=config["device"],
        depth=depth_source,
    script:
        "../scripts/train_field.py"


rule render_stage1:
    input:
        scene=f"{RESULTS}/{{scene}}/scene",
        checkpoint=f"{RESULTS}/{{scene}}/stage1/field.pt",
    output:
        renders=directory(f"{RESULTS}/{{scene}}/stage1/renders"),
        metrics=f"{RESULTS}/{{scene}}/stage1/render_metrics.json",
    log:
        f"{RESULTS}/logs/render_stage1/{{scene}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/render_stage1/{{scene}}.tsv"
    conda:
        "../envs/nerase.yaml"
    threads: 2
    resources:
        mem_mb=4000,
        runtime=30,
    script:
        "../scripts/render_field.py"


rule train_preset:
    # stage one trained with one field preset at the preset's own budget (scene option presets):
    # the accuracy-versus-time curve of each preset, gathered by the summary rule
    input:
        unpack(depth_inputs),
        scene=f"{RESULTS}/{{scene}}/scene",
    output:
        checkpoint=f"{RESULTS}/{{scene}}/presets/{{preset}}/field.pt",
        curve=f"{RESULTS}/{{scene}}/presets/{{preset}}/curve.csv",
        report=f"{RESULTS}/{{scene}}/presets/{{preset}}/train_report.json",
    log:
        f"{RESULTS}/logs/train_preset/{{scene}}.{{preset}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/train_preset/{{scene}}.{{preset}}.tsv"
    wildcard_constraints:
        preset="[A-Za-z0-9_]+",
    conda:
        "../envs/nerase.yaml"
    threads: 2
    resources:
        mem_mb=8000,
        runtime=60,
    params:
        field=lambda wc: scene(wc).preset_field_options(wc.preset),
        seed=config["seed"],
        device=config["device"],
        depth=depth_source,
    script:
        "../scripts/train_field.py"
