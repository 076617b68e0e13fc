#include "tdh/drivers/modbus/access.hpp"

#include <arpa/inet.h>

#include <stdexcept>

namespace tdh::drivers::modbus {

namespace {

std::uint32_t mask_of(int prefix) { return prefix == 0 ? 0u : ~std::uint32_t{0} << (32 - prefix); }

}  // namespace

bool AddressBlock::contains(std::uint32_t address) const { return (address & mask_of(prefix)) == network; }

std::string AddressBlock::to_string() const {
  std::string s = ipv4_to_string(network);
  if (prefix != 32) s += "/" + std::to_string(prefix);
  return s;
}

std::optional<std::uint32_t> parse_ipv4(const std::string& text) {
  in_addr a{};
  // inet_pton accepts only the dotted quad (no "10.1", no octal), which is
  // what a commissioning engineer writes and what the log prints back.
  if (::inet_pton(AF_INET, text.c_str(), &a) != 1) return std::nullopt;
  return ntohl(a.s_addr);
}

std::string ipv4_to_string(std::uint32_t address) {
  in_addr a{};
  a.s_addr = htonl(address);
  char buf[INET_ADDRSTRLEN] = {};
  ::inet_ntop(AF_INET, &a, buf, sizeof buf);
  return buf;
}

AddressBlock parse_address_block(const std::string& text) {
  const auto slash = text.find('/');
  const std::string host = text.substr(0, slash);
  const auto address = parse_ipv4(host);
  if (!address) throw std::invalid_argument("'" + text + "' is not an IPv4 address or a.b.c.d/n block");
  AddressBlock b;
  if (slash != std::string::npos) {
    const std::string bits = text.substr(slash + 1);
    if (bits.empty() || bits.size() > 2 || bits.find_first_not_of("0123456789") != std::string::npos ||
        std::stoi(bits) > 32) {
      throw std::invalid_argument("'" + text + "': the prefix length after '/' must be 0..32");
    }
    b.prefix = std::stoi(bits);
  }
  b.network = *address & mask_of(b.prefix);
  if (b.network != *address) {
    throw std::invalid_argument("'" + text + "' has host bits set: write " + b.to_string() +
                                " for the network or " + host + " for one host");
  }
  return b;
}

ClientList ClientList::parse(const std::vector<std::string>& entries) {
  ClientList l;
  for (const auto& e : entries) l.blocks_.push_back(parse_address_block(e));
  return l;
}

bool ClientList::contains(std::uint32_t address) const {
  for (const auto& b : blocks_) {
    if (b.contains(address)) return true;
  }
  return false;
}

std::string ClientList::to_string() const {
  if (blocks_.empty()) return "nobody";
  std::string s;
  for (const auto& b : blocks_) s += (s.empty() ? "" : ", ") + b.to_string();
  return s;
}

ClientRights AccessPolicy::rights_of(std::uint32_t address) const {
  ClientRights r;
  const bool listed_reader = !read_clients || read_clients->contains(address);
  r.write = write_clients ? write_clients->contains(address) : listed_reader;
  r.read = r.write || listed_reader;
  return r;
}

}  // namespace tdh::drivers::modbus
