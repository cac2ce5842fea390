# The report's figures and the results folder gathered: each scene's render sheet; every job's
# benchmark, every training curve and every metrics JSON as tidy CSVs, plots and a provenance record.


rule render_sheet:
    input:
        unpack(render_sheet_inputs),
    output:
        sheet=report(
            f"{RESULTS}/{{scene}}/render_sheet.png",
            caption="../report/render_sheet.rst",
            category="{scene}",
            subcategory="renders",
        ),
    log:
        f"{RESULTS}/logs/render_sheet/{{scene}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/render_sheet/{{scene}}.tsv"
    conda:
        "../envs/nerase.yaml"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    params:
        views=config["summary"]["sheet_views"],
    script:
        "../scripts/render_sheet.py"


rule summary:
    input:
        targets=all_targets(),
    output:
        benchmarks=f"{RESULTS}/summary/benchmarks.csv",
        curves=f"{RESULTS}/summary/curves.csv",
        metrics=f"{RESULTS}/summary/metrics.csv",
        removal=report(
            f"{RESULTS}/summary/removal.csv",
            caption="../report/summary_removal.rst",
            category="Summary",
        ),
        accuracy_plot=report(
            f"{RESULTS}/summary/accuracy_time.png",
            caption="../report/accuracy_time.rst",
            category="Summary",
        ),
        removal_plot=report(
            f"{RESULTS}/summary/removal_budget.png",
            caption="../report/removal_budget.rst",
            category="Summary",
        ),
        time_plot=report(
            f"{RESULTS}/summary/time_memory.png",
            caption="../report/time_memory.rst",
            category="Summary",
        ),
        provenance=f"{RESULTS}/summary/provenance.json",
    log:
        f"{RESULTS}/logs/summary/summary.log",
    benchmark:
        f"{RESULTS}/benchmarks/summary/summary.tsv"
    conda:
        "../envs/nerase.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    params:
        # the results folder: the one the summary folder lies in
        results=lambda wc, output: os.path.dirname(os.path.dirname(output.provenance)),
        scenes=sorted(SCENES),
        config=config,
        base_dir=workflow.basedir,
    script:
        "../scripts/summarize.py"
