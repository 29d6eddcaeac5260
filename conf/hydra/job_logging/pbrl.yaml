# Hydra's default job logging (hydra/job_logging/default.yaml), except that train.log is opened at the first
# record (delay): a run refused before it logs anything leaves no empty train.log (issue 28).
version: 1
formatters:
  simple:
    format: '[%(asctime)s][%(name)s][%(levelname)s] - %(message)s'
handlers:
  console:
    class: logging.StreamHandler
    formatter: simple
    stream: ext://sys.stdout
  file:
    class: logging.FileHandler
    formatter: simple
    filename: ${hydra.runtime.output_dir}/${hydra.job.name}.log
    delay: true
root:
  level: INFO
  handlers: [console, file]

disable_existing_loggers: false
