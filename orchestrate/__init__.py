"""LAMMPS molecular dynamics of the granular layer under the spring-pulled plate (the paper's
MD section), from Jinja-templated decks to the common run format. This floor knows nothing of
the continuum models.

Modules:

* :mod:`~stickslip.orchestrate.parameters` – the run's parameters as one validated object;
  the contact model's defaults, the collision time and the time step, the packing key.
* :mod:`~stickslip.orchestrate.decks` – renders the templates of ``lmp_inputs/`` into plain
  LAMMPS decks (``stickslip deck``).
* :mod:`~stickslip.orchestrate.lammps_loader` – imports the ``lammps`` module after loading
  the mpich wheel's ``libmpi.so.12`` itself, so that no environment variable is needed.
* :mod:`~stickslip.orchestrate.mpi` – rank, size, sums over ranks, through that library.
* :mod:`~stickslip.orchestrate.engine` – one in-process LAMMPS instance; LAMMPS errors as
  :class:`~stickslip.orchestrate.engine.LammpsError` with LAMMPS's message.
* :mod:`~stickslip.orchestrate.packing` – prepares packings (in an ``lmp`` process) and
  caches them by a hash of what determines them.
* :mod:`~stickslip.orchestrate.snapshot` – one sample of particles and contacts.
* :mod:`~stickslip.orchestrate.profiles` – the order parameter (fraction of non-sliding
  contacts) and the velocity per depth bin.
* :mod:`~stickslip.orchestrate.stress` – the vertical normal stress from the contacts.
* :mod:`~stickslip.orchestrate.shear` – the sheared run, streamed into the run format.
* :mod:`~stickslip.orchestrate.checkpoint` – restart files beside the run file and the
  record tying them to it: what ``--resume`` and ``--from-state`` start from.
* :mod:`~stickslip.orchestrate.launch` – one run as a process: its command line, the MPI
  relaunch, signals, the run file (``stickslip md``).
* :mod:`~stickslip.orchestrate.at_rest` – the at-rest acceptance check (V0 = 0).
"""
