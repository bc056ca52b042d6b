# TorchRL's CSVLogger: one `step,value` file per tag under RUN/csv/scalars/ (no extra package).
name: csv
