"""tactilecli.world"""
