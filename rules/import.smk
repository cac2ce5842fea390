# Scene import into the normalized format, and the COLMAP fallback.


rule colmap_sfm:
    input:
        images=colmap_images,
    output:
        model=directory(f"{RESULTS}/{{scene}}/colmap/sparse"),
        timings=f"{RESULTS}/{{scene}}/colmap/timings.json",
    log:
        f"{RESULTS}/logs/colmap_sfm/{{scene}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/colmap_sfm/{{scene}}.tsv"
    conda:
        "../envs/nerase.yaml"
    threads: 2
    resources:
        mem_mb=4000,
        runtime=60,
    params:
        fmt=lambda wc: scene(wc).format,
        options=import_options,
        colmap=config["colmap"],
        seed=config["seed"],
    script:
        "../scripts/colmap_sfm.py"


rule colmap_accuracy:
    input:
        source=scene_source,
        model=f"{RESULTS}/{{scene}}/colmap/sparse",
        timings=f"{RESULTS}/{{scene}}/colmap/timings.json",
    output:
        report=f"{RESULTS}/{{scene}}/colmap/accuracy.json",
    log:
        f"{RESULTS}/logs/colmap_accuracy/{{scene}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/colmap_accuracy/{{scene}}.tsv"
    conda:
        "../envs/nerase.yaml"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    params:
        options=import_options,
        fmt=lambda wc: scene(wc).format,
    script:
        "../scripts/colmap_accuracy.py"


rule import_scene:
    input:
        unpack(import_inputs),
    output:
        scene=directory(f"{RESULTS}/{{scene}}/scene"),
    log:
        f"{RESULTS}/logs/import_scene/{{scene}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/import_scene/{{scene}}.tsv"
    conda:
        "../envs/nerase.yaml"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=30,
    params:
        options=import_options,
        fmt=lambda wc: scene(wc).format,
    script:
        "../scripts/import_scene.py"
