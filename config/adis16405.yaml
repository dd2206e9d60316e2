# The four real static ADIS16405 recordings (University of Calgary, via SMAC-Group imudata;
# CC BY-NC-SA 4.0), the adis16405-calgary example data set, fetched by name into the data cache on first use:
# `snakemake --cores 2 imu --configfile config/adis16405.yaml`.
imu:
  recordings: ["dataset:adis16405-calgary/*.rda"]
  datasheet: ADIS16405
