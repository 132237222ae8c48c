# (tests added by later work)
