"""Sensor models: from JSBSim truth to the samples Tell's flight computer reads."""
