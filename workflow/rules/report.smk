# Reports: a PDF and a standalone HTML page built from every run's outputs, and the figures
# for `snakemake --report results/report/report.html`.
#
# The figures that need only the fit (Figure 4, the frontier, the overview, the per-station pages)
# are drawn per run beside the Kalman check, from the PSD batches' summaries and the PSDs of the
# stations that get pages; the final assembly reads small files only.


rule report_figures:
    input:
        fit="results/{run}model/fit.json",
        frontier="results/{run}model/frontier.csv",
        envelope="results/{run}envelope.nc",
        segments="results/{run}segments.csv",
        store=PLAN.residual_store,
        validation="results/{run}data/validation.json",
        psd=PLAN.batch_files(".nc"),
        summaries=PLAN.batch_files(".summary.nc"),
    output:
        directory("results/{run}report/pages"),
    log:
        "logs/{run}report_figures.log",
    benchmark:
        "results/{run}benchmarks/report_figures.tsv"
    # started as soon as the fit is there, beside the Kalman check (which it does not need); it declares half
    # the cores, and draws with a process per CPU it may use (a cluster job: its allocation), since the check
    # beside it ends well before it does
    priority: 10
    conda:
        CONDA_ENV
    threads: branch_threads
    resources:
        mem_mb=2000,
        runtime=lambda wc, attempt: int((10 + len(PLAN.stations()) / 100) * attempt),
    params:
        **PLAN.rule_settings("report_figures"),
    script:
        "../scripts/report_figures.py"


rule report:
    input:
        [t for _name, _prefix, _input in PLAN.runs() for t in PLAN.run_targets(_prefix)],
        pages=[f"{_prefix}report/pages" for _name, _prefix, _input in PLAN.runs()],
        imu=["results/imu/model.json", "results/imu/report/pages"] if config["imu"]["in_report"] else [],
    output:
        pdf=report("results/report/report.pdf", caption="../report/pdf.rst", category="Reports"),
        html=report("results/report/summary.html", caption="../report/summary.rst", category="Reports"),
        assets=directory("results/report/assets"),
        figures=report(
            directory("results/report/figures"),
            patterns=["{name}.png"],
            caption="../report/figures.rst",
            category=figure_category,
            subcategory=lambda wildcards, output: figure_labels(wildcards, output)["run"],
            labels=figure_labels,
        ),
    log:
        "logs/report.log",
    benchmark:
        "results/benchmarks/report.tsv"
    conda:
        CONDA_ENV
    # the last job: its figures (the Kalman check, the coverage, the method's) are drawn on every core
    threads: all_threads
    resources:
        mem_mb=2000,
        runtime=30,
    params:
        **PLAN.rule_settings("report"),
    script:
        "../scripts/report.py"
