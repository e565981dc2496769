"""The durable job queue: records (sqlite), scheduling, submit-time validation."""
