"""The V layer: requirements, their assessments and verdicts, ``mbd verify``, its report and the
``mbd`` command line. It sits on top of ``mbd`` (modelling and simulation), ``codegen`` (C) and
``sil`` (running that C); nothing below imports it."""
