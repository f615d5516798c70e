# openapi-python-client's settings for the client scripts/contract-validate.sh generates
# from api/openapi.yaml.
# - `GET /v1/openapi.yaml` answers application/yaml, which the generator does not read:
#   taken as text, the document comes back as the string the server sent.
# - No post-hooks: the check needs the code as generated, not formatted by ruff.
content_type_overrides:
  application/yaml: text/plain
post_hooks: []
