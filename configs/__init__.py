"""The shipped configs and tasks (package data: gac_runtime.configs, see gac_runtime/common/resources.py)."""
