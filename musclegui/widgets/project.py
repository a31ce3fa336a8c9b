"""Projects and autosave live in the Qt-free logic layer; this name stays for older imports."""

from musclegui.logic.project import *  # noqa: F401,F403
from musclegui.logic.project import PROJECT_FILE, apply_project, project_dict, read_project_file  # noqa: F401
