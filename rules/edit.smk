# Edits of the masked object (seed 001) applied to the field: the isolated object pasted into the
# removal chain's stage-two field at its new places; on simulated scenes the simulator's truth of
# each edit and a 2D cut-and-paste baseline, both scored.


rule edit:
    input:
        scene=f"{RESULTS}/{{scene}}/scene",
        stage1=f"{RESULTS}/{{scene}}/stage1/field.pt",
        stage2=f"{RESULTS}/{{scene}}/stage2/{METHOD}/field.pt",
        geometry=f"{RESULTS}/{{scene}}/geometry",
        isolate=f"{RESULTS}/{{scene}}/isolate",
    output:
        folder=report(
            directory(f"{RESULTS}/{{scene}}/edit/{{edit}}"),
            patterns=["path/{name,[^/]+}.html"],
            caption="../report/edit.rst",
            category="{scene}",
            subcategory="edits",
            labels={"edit": "{edit}", "video": "{name}"},
        ),
    log:
        f"{RESULTS}/logs/edit/{{scene}}.{{edit}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/edit/{{scene}}.{{edit}}.tsv"
    wildcard_constraints:
        edit="[A-Za-z0-9_-]+",
    conda:
        "../envs/nerase.yaml"
    threads: 2
    resources:
        mem_mb=6000,
        runtime=30,
    params:
        edit=lambda wc: scene(wc).edit(wc.edit),
        options=config["edit"],
        path=config["removal"]["path"],
        mesh=config["mesh"],
    script:
        "../scripts/edit_field.py"


rule edit_baseline:
    input:
        scene=f"{RESULTS}/{{scene}}/scene",
        masks=f"{RESULTS}/{{scene}}/masks",
        erased=f"{RESULTS}/{{scene}}/erased/{METHOD}",
        edit=f"{RESULTS}/{{scene}}/edit/{{edit}}",
    output:
        folder=directory(f"{RESULTS}/{{scene}}/edit_baseline/{{edit}}"),
    log:
        f"{RESULTS}/logs/edit_baseline/{{scene}}.{{edit}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/edit_baseline/{{scene}}.{{edit}}.tsv"
    wildcard_constraints:
        edit="[A-Za-z0-9_-]+",
    conda:
        "../envs/nerase.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    script:
        "../scripts/edit_baseline.py"


rule simulate_edit:
    input:
        spec=lambda wc: str(scene(wc).simulate),
        gt=f"{RESULTS}/sim/{{scene}}/gt",
    output:
        folder=directory(f"{RESULTS}/sim/{{scene}}/edit/{{edit}}"),
    log:
        f"{RESULTS}/logs/simulate_edit/{{scene}}.{{edit}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/simulate_edit/{{scene}}.{{edit}}.tsv"
    wildcard_constraints:
        edit="[A-Za-z0-9_-]+",
    conda:
        "../envs/nerase.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=20,
    params:
        objects=lambda wc: removal_truth(wc)["removed"],
        edit=lambda wc: scene(wc).edit(wc.edit),
    script:
        "../scripts/simulate_edit.py"


rule edit_metrics:
    input:
        unpack(edit_metric_inputs),
    output:
        csv=report(
            f"{RESULTS}/{{scene}}/edit/metrics.csv",
            caption="../report/edit_metrics.rst",
            category="{scene}",
            subcategory="edits",
        ),
        summary=f"{RESULTS}/{{scene}}/edit/metrics.json",
    log:
        f"{RESULTS}/logs/edit_metrics/{{scene}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/edit_metrics/{{scene}}.tsv"
    conda:
        "../envs/nerase.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    params:
        names=lambda wc: [e["name"] for e in scene_edits(wc)],
        inputs=lambda wc: scene(wc).input_quality(),
    script:
        "../scripts/edit_metrics.py"
