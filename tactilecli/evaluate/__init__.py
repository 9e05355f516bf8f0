"""tactilecli.evaluate"""
