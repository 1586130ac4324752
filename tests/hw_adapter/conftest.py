from tests.orchestrator.conftest import built_fmus  # noqa: F401 - the session's fresh FMUs
