# Reports: a PDF and a standalone HTML page built from every run's outputs, and the figures
# for `snakemake --report results/report/report.html`.


rule report:
    input:
        [t for _name, _prefix, _input in runs() for t in run_targets(_prefix)],
    output:
        pdf=report("results/report/report.pdf", caption="../report/pdf.rst", category="Reports"),
        html=report("results/report/summary.html", caption="../report/summary.rst", category="Reports"),
        figures=report(
            directory("results/report/figures"),
            patterns=["{name}.png"],
            caption="../report/figures.rst",
            category="Figures",
            labels={"figure": "{name}"},
        ),
    params:
        runs=[(_name, _prefix) for _name, _prefix, _input in runs()],
    threads: config["psd"]["threads"]
    conda:
        CONDA_ENV
    log:
        "logs/report.log",
    benchmark:
        "results/benchmarks/report.tsv"
    script:
        "../scripts/report.py"
