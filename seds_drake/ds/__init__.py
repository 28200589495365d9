"""The learned motion generators: GMM, SEDS and its exact derivatives, QuatDS on unit quaternions,

speed-limited flows, rollouts.
"""
