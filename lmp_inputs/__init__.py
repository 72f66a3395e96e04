"""The LAMMPS deck templates (Jinja), package data read by :mod:`stickslip.orchestrate.decks`
through importlib.resources: ``prepare.lmp.j2`` pours and settles a packing under the plate,
``shear.lmp.j2`` pulls the plate through the spring."""
