"""Picking and placing (``rov.pick``, ``rov.place``), as in the paper's field procedure: one
small unit per mission state (approach.py: approach and settle or land; reach.py and
close.py: the pick; verify.py: perception's verdict; place.py), sequenced by picker.py."""
