"""The shipped scene files (TOML), package data: ``stickslip scene NAME`` finds them by name
(:mod:`stickslip.core.resources`)."""
