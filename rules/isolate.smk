# The masked object isolated in 3D from a few views' masks (seed 001): a carve refined by the
# seed's optimisation, boxed on the removal geometry's support plane.


rule isolate:
    input:
        scene=f"{RESULTS}/{{scene}}/scene",
        checkpoint=f"{RESULTS}/{{scene}}/stage1/field.pt",
        masks=f"{RESULTS}/{{scene}}/masks",
        masks_report=f"{RESULTS}/{{scene}}/masks_report.json",
        geometry=f"{RESULTS}/{{scene}}/geometry",
    output:
        folder=directory(f"{RESULTS}/{{scene}}/isolate"),
    log:
        f"{RESULTS}/logs/isolate/{{scene}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/isolate/{{scene}}.tsv"
    conda:
        "../envs/nerase.yaml"
    threads: 2
    resources:
        mem_mb=4000,
        runtime=20,
    params:
        isolate=config["isolate"],
    script:
        "../scripts/isolate.py"
