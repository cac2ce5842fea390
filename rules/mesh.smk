# The stage-one field's coloured surface: marching cubes over its density, cleaned, in the
# capture's world units (mesh.ply, points.ply, a picture, the report).


rule mesh:
    input:
        scene=f"{RESULTS}/{{scene}}/scene",
        checkpoint=f"{RESULTS}/{{scene}}/stage1/field.pt",
    output:
        folder=report(
            directory(f"{RESULTS}/{{scene}}/mesh"),
            patterns=["{name,[^/]+}.png"],
            caption="../report/mesh.rst",
            category="{scene}",
            subcategory="mesh",
        ),
    log:
        f"{RESULTS}/logs/mesh/{{scene}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/mesh/{{scene}}.tsv"
    conda:
        "../envs/nerase.yaml"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=20,
    params:
        mesh=config["mesh"],
    script:
        "../scripts/mesh.py"
