"""The C backend of the step IR and the per-ECU packaging of its output.

* ``codegen.profiles``: target profiles (integer widths, shifts, division, base rate);
* ``codegen.names``: model names and texts made safe as C identifiers and comments;
* ``codegen.ccode``: what the printer hands to the templates (``ComponentCode``);
* ``codegen.cprint``: step IR -> C statements;
* ``codegen.package``: templates (``codegen/templates``) -> ``generated_c/<ecu>/``, atomically,
  with the manifest; ``mbd codegen`` calls it;
* ``codegen/runtime/mbd_fixpt.h``: the fixed-point helpers the generated code calls.

Nothing is imported here, so ``import codegen.names`` stays cheap.
"""
