# NGL troposphere archives (SITE.YYYY.trop.zip of daily SINEX files at 5 min) with NGL's station list.
# Make the example data first:  .venv/bin/python -m tropobound.synthetic.products resources/products
# Then, from the project root:   .venv/bin/snakemake --cores 2 --configfile config/products_ngl.yaml
ztd:
  files: ["resources/products/ngl/*.trop.zip"]
  stations_csv: resources/products/ngl/llh.out   # NGL's llh list: SITE lat lon height (longitude 0-360)
  models: [mops]
