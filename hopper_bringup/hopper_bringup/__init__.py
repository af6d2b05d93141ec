"""hopper_bringup"""
