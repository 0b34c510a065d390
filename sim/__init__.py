"""GridHome: a household grid simulator with ALFRED's task types. Imports nothing of ours."""
