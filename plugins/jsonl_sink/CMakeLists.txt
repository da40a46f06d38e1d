safeland_add_plugin(NAME jsonl_sink SOURCES src/jsonl_sink.cpp)
