"""Motion database: sequences, loaders, the built-in FACS database, preparation."""
