# Troposphere SINEX from a network: daily SINEX_TRO 1.00 files and weekly 2.00 combinations, mixed
# (the same epochs in both are resolved by the nearest-centred file and counted as duplicate_file).
# Make the example data first:  .venv/bin/python -m tropobound.synthetic.products resources/products
# Then, from the project root:   .venv/bin/snakemake --cores 2 --configfile config/products_sinex.yaml
ztd:
  files: ["resources/products/sinex_v1/*.TRO", "resources/products/sinex_v2/*.TRO.gz"]
  models: [mops]
