# Removal geometry (NeRaser 3.3-3.6): support plane, occupancy grid, object box, never-seen area.


rule removal_geometry:
    input:
        unpack(geometry_inputs),
    output:
        geometry=report(
            directory(f"{RESULTS}/{{scene}}/geometry"),
            patterns=["{name,[^/]+}.png"],
            caption="../report/geometry.rst",
            category="{scene}",
            subcategory="geometry",
        ),
        report=f"{RESULTS}/{{scene}}/geometry_report.json",
    log:
        f"{RESULTS}/logs/removal_geometry/{{scene}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/removal_geometry/{{scene}}.tsv"
    conda:
        "../envs/nerase.yaml"
    threads: 2
    resources:
        mem_mb=4000,
        runtime=20,
    params:
        tau=lambda wc: scene(wc).geometry_tau,
        plane=lambda wc: scene(wc).geometry_plane,
        depth=depth_source,
    script:
        "../scripts/removal_geometry.py"
