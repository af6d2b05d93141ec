"""hopper_control"""
