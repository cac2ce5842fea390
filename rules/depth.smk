# Multi-view depth for captures without depth (or withholding it): scene option depth_source.


rule estimate_depth:
    input:
        scene=f"{RESULTS}/{{scene}}/scene",
    output:
        depth=directory(f"{RESULTS}/{{scene}}/depth"),
        sheet=f"{RESULTS}/{{scene}}/depth_sheet.png",
        report=f"{RESULTS}/{{scene}}/depth_report.json",
    log:
        f"{RESULTS}/logs/estimate_depth/{{scene}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/estimate_depth/{{scene}}.tsv"
    conda:
        "../envs/nerase.yaml"
    threads: 2
    resources:
        mem_mb=4000,
        runtime=30,
    params:
        options=lambda wc: scene(wc).depth_estimation,
    script:
        "../scripts/estimate_depth.py"
