"""`aerovis report`: one self-contained HTML page (and optional PNGs) about a run's records."""
