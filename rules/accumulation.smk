# The accumulation (opacity) maps of every render set measured: per view the share of pixels with
# opacity >= threshold and the mean opacity (CSV), per set a summary (JSON). Render sets: stage1,
# stage2.VARIANT, path.with_object / path.without_object, boost.boosted / boost.control.


rule accumulation:
    input:
        unpack(accumulation_inputs),
    output:
        csv=f"{RESULTS}/{{scene}}/accumulation/{{renders}}.csv",
        summary=f"{RESULTS}/{{scene}}/accumulation/{{renders}}.json",
    log:
        f"{RESULTS}/logs/accumulation/{{scene}}.{{renders}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/accumulation/{{scene}}.{{renders}}.tsv"
    wildcard_constraints:
        renders=r"stage1|stage2\.[A-Za-z0-9_]+|path\.(with_object|without_object)|boost\.(boosted|control)",
    conda:
        "../envs/nerase.yaml"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    params:
        threshold=config["accumulation"]["threshold"],
        renders=accumulation_set,
    script:
        "../scripts/accumulation.py"
