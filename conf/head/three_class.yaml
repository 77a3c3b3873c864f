# Exp. 1: ROBOT=0, LEFT=1, RIGHT=2 (GROUP sequences are left out)
name: three_class
