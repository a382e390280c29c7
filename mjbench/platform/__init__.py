"""The physical platform: parameters, the nominal design model and the MuJoCo plant builder."""
