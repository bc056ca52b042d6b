# MLflow through TorchRL's MLFlowLogger (pip install -e ".[mlflow]"); the config goes in as the
# run's parameters.
name: mlflow
# A tracking server (http://host:5000) or a database URI; null: RUN/mlflow.db, a local SQLite
# store (MLflow >= 3.10 no longer takes a plain folder). A resumed run starts a new MLflow run.
tracking_uri: null
# The MLflow experiment the runs are grouped under.
experiment: ahc
