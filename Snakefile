# nerase: erase objects from posed 3D captures, rebuild NeRFs of the result, measure them.
# Run:  snakemake --cores 2        (see README.md)
import os


configfile: os.path.join(workflow.basedir, "config", "config.yaml")


include: "rules/common.smk"
include: "rules/simulate.smk"
include: "rules/import.smk"
include: "rules/depth.smk"
include: "rules/field.smk"
include: "rules/masks.smk"
include: "rules/geometry.smk"
include: "rules/removal.smk"
include: "rules/accumulation.smk"
include: "rules/boost.smk"
include: "rules/mesh.smk"
include: "rules/isolate.smk"
include: "rules/edit.smk"
include: "rules/summary.smk"


report: "report/workflow.rst"


rule all:
    default_target: True
    input:
        all_targets(),
        f"{RESULTS}/summary/provenance.json",


rule imports:
    input:
        [f"{RESULTS}/{name}/scene" for name in SCENES],
