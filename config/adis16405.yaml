# The four real static ADIS16405 recordings (University of Calgary, via SMAC-Group imudata;
# CC BY-NC-SA 4.0) in ../shared: `snakemake --cores 2 imu --configfile config/adis16405.yaml`.
# Run from the project's root (the path is relative to it).
imu:
  recordings: ["../shared/data/imu_adis16405_calgary/*.rda"]
  datasheet: ADIS16405
