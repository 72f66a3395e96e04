"""LAMMPS molecular dynamics of the granular layer under the spring-pulled plate (the paper's
MD section), from Jinja-templated decks to the common run format.

Modules:

* :mod:`orchestrate.parameters` – the run's parameters as one validated object; the contact
  model's defaults, the collision time and the time step, step counts, the packing key.
* :mod:`orchestrate.decks` – renders ``lmp_inputs/prepare.lmp.j2`` and ``shear.lmp.j2`` into
  plain LAMMPS decks (``stickslip deck``).
* :mod:`orchestrate.lammps_loader` – imports the ``lammps`` module after loading the mpich
  wheel's ``libmpi.so.12`` itself, so that no environment variable is needed.
* :mod:`orchestrate.mpi` – rank, size, sum over ranks, through that MPI library (ctypes).
* :mod:`orchestrate.engine` – one in-process LAMMPS instance; LAMMPS errors as
  :class:`~orchestrate.engine.LammpsError` with LAMMPS's message.
* :mod:`orchestrate.packing` – prepares packings (in an ``lmp`` process) and caches them by a
  hash of what determines them.
* :mod:`orchestrate.snapshot` – one sample of particles and contacts from the running instance.
* :mod:`orchestrate.profiles` – the order parameter (fraction of non-sliding contacts) and the
  velocity per depth bin.
* :mod:`orchestrate.stress` – the vertical normal stress through the layer from the contacts.
* :mod:`orchestrate.shear` – the sheared run, streamed into :class:`stickslip.runformat.Run`.
* :mod:`orchestrate.checkpoint` – restart files beside the run file and the record tying them
  to it: what ``--resume`` and ``--from-state`` start from.
* :mod:`orchestrate.agreement` – whether two runs that parted ways agree statistically.
* :mod:`orchestrate.at_rest` – the at-rest acceptance check (V0 = 0).
* :mod:`orchestrate.cli` – the ``stickslip deck`` and ``stickslip md`` subcommands.
"""
