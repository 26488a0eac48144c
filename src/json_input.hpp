#pragma once
// Reading JSON files users give settle (robot descriptions, model files, shapers) safely: a
// nesting bound checked before parsing (nothing settle writes nests deeper than 5 levels, and
// a deeply nested document would otherwise exhaust the stack when a message shows it),
// messages in the user's words (the field path and what was wrong, the line and column of a
// syntax error), and values shown in messages cut short with invalid UTF-8 replaced.
//
// Private to settle::io and settle::robot. It turns on nlohmann::json's diagnostics (the
// path of the offending field in every type or key error), so include it before any other
// header that includes <nlohmann/json.hpp>; nlohmann gives the diagnostic build its own ABI
// namespace, so translation units with and without it do not clash.

#ifndef JSON_DIAGNOSTICS
#define JSON_DIAGNOSTICS 1
#endif
#include <cstddef>
// g++ 12 reports a false -Warray-bounds inside std::map (first included here) where the
// diagnostic mode's set_parents() is inlined.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Warray-bounds"
#endif
#include <map>
#include <nlohmann/json.hpp>
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif
#include <string>
#include <string_view>

#include "settle/error.hpp"

namespace settle::detail {

/// Deepest nesting of arrays and objects accepted in an input JSON document.
inline constexpr std::size_t kMaxJsonDepth = 64;

/// nlohmann's message without its "[json.exception.type_error.302] " tag, the field path it
/// names turned into words: "field 'training/samples': type must be number, but is string".
inline std::string json_error_text(const nlohmann::json::exception& e) {
  std::string text = e.what();
  if (const auto close = text.find("] ");
      text.rfind("[json.exception.", 0) == 0 && close != std::string::npos) {
    text.erase(0, close + 2);
  }
  if (text.size() > 1 && text[0] == '(' && text[1] == '/') {
    const auto close = text.find(") ");
    if (close != std::string::npos) {
      text = "field '" + text.substr(2, close - 2) + "': " + text.substr(close + 2);
    }
  }
  const std::string syntax = "syntax error while parsing ";
  if (const auto at = text.find("parse error at "); at == 0) {
    // "parse error at line 3, column 1: syntax error while parsing object - unexpected end of
    // input; expected string literal" → "line 3, column 1: unexpected end of input; expected
    // string literal (is the file truncated?)"
    const auto colon = text.find(": ");
    std::string where = colon == std::string::npos ? "" : text.substr(15, colon - 15);
    std::string why = colon == std::string::npos ? text : text.substr(colon + 2);
    if (why.rfind(syntax, 0) == 0) {
      if (const auto dash = why.find(" - "); dash != std::string::npos) why.erase(0, dash + 3);
    }
    if (why.find("end of input") != std::string::npos) why += " (is the file truncated?)";
    text = where.empty() ? why : where + ": " + why;
  }
  // The parser quotes what it read, which may be a whole line of a large file.
  if (text.size() > 200) text = text.substr(0, 197) + "...";
  return text;
}

/// A JSON value as shown in a message: compact, invalid UTF-8 replaced, at most 40 bytes.
inline std::string json_excerpt(const nlohmann::json& value) {
  // dump() recurses; the documents it is used on passed check_json_depth().
  std::string text = value.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  if (text.size() > 40) text = text.substr(0, 37) + "...";
  return text;
}

/// Throws InvalidData naming `source` when arrays and objects nest deeper than kMaxJsonDepth
/// (strings are skipped, so brackets inside them do not count).
inline void check_json_depth(std::string_view text, const std::string& source) {
  std::size_t depth = 0;
  bool in_string = false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (in_string) {
      if (c == '\\') {
        ++i;
      } else if (c == '"') {
        in_string = false;
      }
    } else if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      if (++depth > kMaxJsonDepth) {
        throw InvalidData(source + ": JSON nested deeper than " + std::to_string(kMaxJsonDepth) +
                          " levels (at byte " + std::to_string(i) +
                          "); settle's files nest at most a few levels");
      }
    } else if ((c == ']' || c == '}') && depth > 0) {
      --depth;
    }
  }
}

/// Parses an input document: check_json_depth(), then nlohmann's parser, its syntax errors
/// reported as InvalidData "<source>: not valid JSON: line L, column C: <reason>".
inline nlohmann::json parse_json_input(std::string_view text, const std::string& source) {
  check_json_depth(text, source);
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    const bool at_end = e.byte >= text.size() && text.size() > 0;
    const std::string message = json_error_text(e);
    throw InvalidData(source + ": not valid JSON: " + message +
                      (at_end && message.find("truncated") == std::string::npos
                           ? " (the text ends there: is the file truncated?)"
                           : ""));
  } catch (const nlohmann::json::exception& e) {
    throw InvalidData(source + ": not valid JSON: " + json_error_text(e));
  }
}

}  // namespace settle::detail
