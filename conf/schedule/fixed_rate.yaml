# One preference per episodes_per_preference training episodes (the schema's default 14; the paper observed 13-15).
name: fixed_rate
