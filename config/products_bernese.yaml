# Bernese GNSS Software troposphere files (.TRP, weekly) and the network's station csv.
# Make the example data first:  .venv/bin/python -m tropobound.synthetic.products resources/products
# Then, from the project root:   .venv/bin/snakemake --cores 2 --configfile config/products_bernese.yaml
ztd:
  files: ["resources/products/bernese/*.TRP"]
  stations_csv: resources/products/bernese/stations.csv
  models: [mops]
