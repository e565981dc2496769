"""The ISO 230-2 sequencer: the plan (pure) and its execution against the drivers."""
