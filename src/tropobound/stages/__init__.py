"""What the workflow's rules call, one module per stage: spectra, fit, verify, imu; provenance; logging."""
