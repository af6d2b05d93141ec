"""hopper_sim"""
