"""Topics of the teleop domain: rows of the topic table (see shared/topics/table.py)."""

from shared.topics.table import Topic

TOPICS: list[Topic] = []
