"""The MCAP log: schemas, writer and reader."""
