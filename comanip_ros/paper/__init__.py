"""The paper's figures (Azad, Babic, Mistry, ICRA 2017) reproduced: ``comanip figures``."""
