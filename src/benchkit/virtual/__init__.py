"""Virtual test worlds that write sample data in the data-contract formats.

The truth models here are independent of the code they are used to test: this package imports
nothing from ``benchkit.sim``, ``benchkit.maps``, ``benchkit.diagnose`` or ``benchkit.reduce``
(``tests/virtual/test_drum_isolation.py`` enforces it). The virtual rig (``rig``) writes bench
campaigns; the virtual drum (``drum``) drives its own model of the paper's test car.
"""
