"""Results kept in the repository. The trade tables (``tradeoff/*.csv``) are package data,
which ``stickslip scene`` reads (:mod:`stickslip.core.resources`); the MD run files
(``md/*.h5``) and the plots stay in the repository only."""
