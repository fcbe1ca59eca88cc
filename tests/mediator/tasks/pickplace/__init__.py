"""Tests of Pick&Place as a mediator task (mediator/tasks/pickplace/)."""
