# NeRF This! boosting of the stage-one field: walked views inpainted where the field's
# accumulation is low, trained on and replaced in turn, next to the same field trained as long
# without them (the control); checkpoint tables, walked cameras and pictures in one folder.


rule boost:
    input:
        unpack(boost_inputs),
        scene=f"{RESULTS}/{{scene}}/scene",
        checkpoint=f"{RESULTS}/{{scene}}/stage1/field.pt",
    output:
        folder=report(
            directory(f"{RESULTS}/{{scene}}/boost"),
            patterns=["{name,[^/]+}.png"],
            caption="../report/boost.rst",
            category="{scene}",
            subcategory="boosting",
        ),
    log:
        f"{RESULTS}/logs/boost/{{scene}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/boost/{{scene}}.tsv"
    conda:
        "../envs/nerase.yaml"
    threads: 2
    resources:
        mem_mb=12000,
        runtime=120,
    params:
        boost=config["boost"],
        seed=config["seed"],
        device=config["device"],
    script:
        "../scripts/boost.py"
