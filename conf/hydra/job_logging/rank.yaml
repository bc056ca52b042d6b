# Logging of the ranks > 0 of a data-parallel run (`ahc.hydra_app.rank_overrides` selects it):
# rank 0 writes RUN/train.log and the console as usual; the other ranks write no file into the
# run folder and print only warnings and errors, tagged with their rank.
version: 1
formatters:
  rank:
    format: '[%(asctime)s][rank ${oc.env:RANK,?}][%(name)s][%(levelname)s] - %(message)s'
handlers:
  console:
    class: logging.StreamHandler
    formatter: rank
    stream: ext://sys.stderr
root:
  level: WARNING
  handlers: [console]

disable_existing_loggers: false
