"""Helpers the tests share, importable as ``support.<module>`` (pytest's ``pythonpath`` has
``tests``): exact fixed-point references (``exact``), the block test harness (``block_harness``),
the rtamt STL oracle (``stl_oracle``), building a cffi extension in a test folder (``cbuild``) and
what the SIL build tests run in a sanitized subprocess (``sil_helpers``)."""
