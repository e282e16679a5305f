// Small string helpers shared by config, CLI and data code.
#pragma once
#include <string>
#include <string_view>
#include <vector>

namespace sw {

/// Levenshtein edit distance (used for "did you mean" suggestions).
size_t edit_distance(std::string_view a, std::string_view b);

/// The candidate closest to `word`, or "" when none is close enough to be a plausible typo.
std::string closest_match(std::string_view word, const std::vector<std::string>& candidates);

std::vector<std::string> split(std::string_view s, char sep);
std::string join(const std::vector<std::string>& parts, std::string_view sep);

/// Shortest decimal text that parses back to exactly `v` ("0.1", not "0.10000000000000001").
std::string format_double(double v);

/// `v` with `digits` significant digits, as printf's %.*g and an ostream's precision(digits) write it ("0.333",
/// "2.5e-05", "inf", "nan").
std::string format_significant(double v, int digits);

/// A number as a person writes it in a message: integers without a decimal point ("1", "100000", "-1"), others
/// as format_double ("0.01", "2.5e-05"), infinities as "inf" / "-inf".
std::string readable_number(double v);

/// 64-bit FNV-1a hash, as 16 lower-case hex digits.
std::string fnv1a_hex(std::string_view data);

}  // namespace sw
